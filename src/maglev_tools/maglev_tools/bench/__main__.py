"""`python -m maglev_tools.bench` (`make bench`)."""
import sys

from maglev_tools.bench.runs import main

sys.exit(main())
