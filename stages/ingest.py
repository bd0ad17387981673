"""DVC stage `ingest`: validate a recording and write its manifest into the run layout."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("ingest", __doc__)
