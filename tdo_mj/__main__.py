import sys

from tdo_mj.cli import main

sys.exit(main())
