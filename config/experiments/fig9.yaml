# Fig. 9: the bound holds for every κ (Remark 11: κ, k1, k2 are tuning parameters).
description: ADCBC on the uncertain plant for κ ∈ {0.05, 0.1, 0.5, 1} (Fig. 9)
params_file: ../sec52.yaml
runs:
  - {name: kappa_0.05, label: κ = 0.05, parameters: {ac_controller: {kappa: 0.05}}}
  - {name: kappa_0.1, label: κ = 0.1, parameters: {ac_controller: {kappa: 0.1}}}
  - {name: kappa_0.5, label: κ = 0.5, parameters: {ac_controller: {kappa: 0.5}}}
  - {name: kappa_1, label: κ = 1, parameters: {ac_controller: {kappa: 1.0}}}
claims:
  - check: inside_bound
    runs: [kappa_0.05, kappa_0.1, kappa_0.5, kappa_1]
    paper: The DDCP is guaranteed for every κ tried (Fig. 9)
figures:
  - kind: comparison
    runs: [kappa_0.05, kappa_0.1, kappa_0.5, kappa_1]
    file: fig9.png
    title: ADCBC for several κ (cf. Fig. 9)
