# Sec. 5.2, Figs. 7 and 8: the time-varying uncertain plant with the initial deviation.
description: Uncertain plant — ADCBC vs the conventional adaptive CBC (Sec. 5.2, Figs. 7–8)
params_file: ../sec52.yaml
runs:
  - name: adcbc
    label: ADCBC
    parameters:
      ac_controller: {controller_type: adcbc}
  - name: acbc
    label: ACBC
    parameters:
      ac_controller: {controller_type: acbc}
claims:
  - check: inside_bound
    runs: [adcbc]
    paper: ADCBC keeps every |e_i| < ϑ_i for the whole move (Sec. 5.2, Fig. 7)
  - check: leaves_bound
    runs: [acbc]
    paper: The conventional adaptive CBC tracks but breaks the bound (Sec. 5.2, Fig. 7)
  - check: w_above
    run: adcbc
    level: -0.5
    paper: W > −0.5 throughout, so Assumption 1 holds (Fig. 8a)
figures:
  - kind: comparison
    runs: [adcbc, acbc]
    file: fig7.png
    title: Uncertain plant — ADCBC vs ACBC (cf. Fig. 7)
  - kind: assumption_w
    runs: [adcbc]
    file: fig8a.png
    title: Assumption 1's W along the ADCBC run (cf. Fig. 8a)
