#!/usr/bin/env python3
"""A chain of N 2 kg masses on N hardening Kelvin-Voigt mounts as a model file.

Mass i sits on mount i to mass i-1 (the first to ground), 1 N on the last mass; each mount's
stiffness is k0 (1 + 0.1 X^2) (X in mm p-p) with constant damping, as in
data/models/two_mass_chain_hardening.toml. Usage: tools/chain_model.py N > chain.toml
(`mountfrf bench --chain` builds the same chain in-process).
"""
import sys


def chain(n: int) -> str:
    out = [f'name = "chain of {n} masses on hardening rubber mounts"', ""]
    for i in range(n):
        out += ["[[body]]", f'name = "m{i + 1}"', "mass_kg = 2.0", ""]
    for i in range(n):
        below = "ground" if i == 0 else f"m{i}"
        out += [
            "[[mount]]",
            f'name = "k{i + 1}"',
            f'between = ["m{i + 1}", "{below}"]',
            "k_n_per_m = [4000.0, 0.0, 400.0]",
            "c_n_s_per_m = 2.5",
            "",
        ]
    out += ["[[force]]", f'on = "m{n}"', "amplitude_n = 1.0"]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    if len(sys.argv) != 2 or not sys.argv[1].isdigit() or int(sys.argv[1]) < 1:
        sys.exit("usage: chain_model.py N  (N >= 1 masses)")
    sys.stdout.write(chain(int(sys.argv[1])))
