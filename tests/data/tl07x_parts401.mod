* TL07X_P401 operational amplifier "macromodel" subcircuit (a test fixture of piezo-smc)
* laid out as TI's "Parts release 4.01" files are: lower-case cards, a tab after the name,
* and a DOS end-of-file byte 0x1A after .ends; the model is piezo-smc's own Boyle model of the
* TL07x (circuits/vendor.py boyle_model, the built-in tl07x figures).
* connections:   non-inverting input
*                | inverting input
*                | | positive power supply
*                | | | negative power supply
*                | | | | output
*                | | | | |
.subckt TL07X_P401	 1 2 3 4 5
*
  iss 3 10 dc 0.000195
  j1 11 2 10 JX
  j2 12 1 10 JX
  rd1 4 11 3536.78
  rd2 4 12 3536.78
  rss 10 99 1e9
  egnd 99 0 POLY(2) (3,0) (4,0) 0 0.5 0.5
  ga 6 0 11 12 0.000282743
  r2 6 9 100e3
  vb 9 0 dc 0
  c2 6 7 1.5e-11
  fb 7 99 POLY(3) VB VC VE 0 1.41471e+07 -5e+06 5e+06
  ro2 7 99 50
  ro1 7 5 50
  dc 5 53 DX
  de 54 5 DX
  vc 3 53 dc 2.20507
  ve 54 4 dc 2.20507
  dp 4 3 DX
.model DX D(IS=8e-16)
.model JX PJF(IS=15e-12 BETA=0.000204984 VTO=-1)
.ends
