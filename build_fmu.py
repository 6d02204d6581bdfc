"""Build the FMUs from this checkout: ``twospeed fmu build`` (twospeed/cosim/fmu_build.py) under its old name.

    python build_fmu.py [--fmi {2,3,both}] [--out DIR] [--stock-library] [--variables-table]

The exit code is the number of problems found (0 = valid FMUs; 2 also when a build tool is missing).
"""

import sys

from twospeed.cosim.fmu_build import main

if __name__ == "__main__":
    sys.exit(min(main(), 255))
