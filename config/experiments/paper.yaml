# Every experiment of the paper's Sec. 5.
description: The paper's Sec. 5 — Figs. 5–9
include: [fig5_6, fig7_8, fig9]
