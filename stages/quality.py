"""DVC stage `quality`: online quality assessment by bounded recoverability -- the collection decision (accept /
repairable / recapture), score Q, per-finger contact states, failure attribution and a PNG report."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("quality", __doc__)
