"""The panda spec of robots/panda.yaml under the link-side controller (66) at K_P = 20 N m/rad.

Checks conditions (7), (8), holds a pose through a push at t = 1 s, prints a summary and
writes panda.png next to this script (or in --out). Shows the live view unless --no-view.

Run:  python examples/panda.py [--no-view] [--duration 4] [--out DIR]
"""

import sys

import _arm

if __name__ == "__main__":
    sys.exit(_arm.main("panda", __doc__))
