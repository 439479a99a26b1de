"""``python -m gtslam`` runs the command line."""

from __future__ import annotations

import sys

from gtslam.cli import main

sys.exit(main())
