"""`python -m maglevd.cli ...`: the same as the `maglevd` command."""
import sys

from maglevd.cli.main import main

sys.exit(main())
