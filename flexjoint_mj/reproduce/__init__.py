"""The reproduction study of the paper: ``python -m flexjoint_mj.reproduce``.

The paper's Simulations 1-5 and Table 5, judged claim by claim, with the PD
baselines and the robustness study the paper lacks. Modules:

- :mod:`.statistics`: seed summaries and the comparison of two kinds;
- :mod:`.claims`: the paper's claims and the verdict rules (written before the results);
"""
