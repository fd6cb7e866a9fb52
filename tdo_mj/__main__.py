import sys

from tdo_mj.cli.main import main

sys.exit(main())
