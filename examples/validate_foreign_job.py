"""Validate a job that hp6glue did not write against the bundled example cell.

What it shows: ``hp6glue.validate.validate_job`` reads any INFORM job (taught at the pendant, written by an
offline-programming tool, or by hp6glue), places every position in the cell, and runs the checks an
offline-programming simulator would run: reach, joint limits, configuration, singularities, joint speeds,
collisions of robot and gun with glass, fixture and table, and the controller's INFORM rules. The verdict is
SAFE only when every position was placed, solved and checked; UNSAFE when a check failed; NOT VALIDATED when
a check could not run (say a PULSE job without the cell's pulse data, another robot, a tool the cell does not
define) -- never SAFE for what was not checked.

Without an argument it validates a short job as a pendant would hold it: taught by hand in user frame 1
(the glass), approaching the bead's start, gluing 10 mm along it, and leaving. With a path (for example a
job of the corpus: ``$HP6GLUE_CORPUS/jbi/PROG1-ROBODK.JBI``) it validates that file instead.

Usage: ``python examples/validate_foreign_job.py [JOB.JBI]``. Exit 0 for SAFE, 1 for UNSAFE or NOT VALIDATED,
2 for bad input (a missing or malformed job).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from hp6glue import InputError
from hp6glue.validate import validate_job

# Taught at the pendant on the example cell: USER frame 1 is the glass, TOOL 1 the glue gun (mm, deg).
TAUGHT_JOB = """\
/JOB
//NAME TOUCHUP
//POS
///NPOS 4,0,0,0,0,0
///USER 1
///TOOL 1
///POSTYPE USER
///RECTAN
///RCONF 1,0,0,0,1,0
C00000=-372.124,-210.605,72.677,177.4370,-13.2141,4.1896
C00001=-358.263,-212.279,14.324,177.4370,-13.2141,4.1896
C00002=-348.263,-212.279,14.324,175.0784,-10.2866,6.1409
C00003=-362.124,-210.605,72.677,175.0784,-10.2866,6.1409
//INST
///DATE 2026/12/01 08:00
///ATTR SC,RW
///GROUP1 RB1
NOP
'V= in mm/s
MOVJ C00000 VJ=10.00
MOVL C00001 V=50.0 PL=0
DOUT OT#(1) ON
MOVL C00002 V=20.0 PL=0
DOUT OT#(1) OFF
MOVL C00003 V=50.0 PL=0
END
"""


def main(job: Path) -> int:
    outcome = validate_job(job, None)  # None: the bundled example cell
    print(f"{job.name}: {outcome.report.verdict}")
    for check in outcome.checks:
        if check.failed or not check.ran:
            print(f"  {check}")
    print(f"  {sum(c.ran and not c.failed for c in outcome.checks)} of {len(outcome.checks)} checks passed")
    return 0 if outcome.ok else 1


if __name__ == "__main__":
    try:
        if len(sys.argv) > 1:
            sys.exit(main(Path(sys.argv[1])))
        with tempfile.TemporaryDirectory() as tmp:
            taught = Path(tmp) / "TOUCHUP.JBI"
            taught.write_text(TAUGHT_JOB, encoding="ascii")
            sys.exit(main(taught))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
