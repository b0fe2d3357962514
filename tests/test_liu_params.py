"""The Liu parameters are declared with units and sources and listed by `piezo-smc params`."""

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.liu.sets import liu_parameters


def test_every_liu_parameter_has_unit_and_source():
    rows = liu_parameters()
    assert len(rows) > 40
    for name, value, unit, source in rows:
        assert source, name
        assert unit or isinstance(value, bool), name


def test_params_lists_liu(capsys):
    assert main(["params"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("liu.plant.Fn "))
    assert "8.634" in line and "Table 2" in line and " N " in line
    assert "liu.ifc.v_hold" in out and "set 'stated' (field default 2" in out
    assert "liu.dual.tol" in out and "liu.dsp.sensor_lsb" in out
