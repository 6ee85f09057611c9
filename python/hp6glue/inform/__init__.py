"""INFORM jobs (.JBI) for Yaskawa controllers: the job model, the writer, the parser and the NX100 rules.

``parse_job(path_or_text) -> Job`` reads any job; ``write_job(job, controller="NX100", **options) -> str``
checks the controller's rules and renders the job through the Jinja2 templates in ``templates/``;
``save_job`` writes it atomically (split into parts called from a main job when it is too long);
``job_from_program`` builds a job from the planner's arrays, ``program_to_job`` / ``save_program`` from a
planned program; ``fit_pulses`` gives the pulse data that makes
PULSE jobs checkable. See docs/inform.md.
"""

from __future__ import annotations

from .build import (
    IoEvent,
    joints_to_pulses,
    part_name,
    poses_to_rectan,
    pulses_to_joints,
    rectan_to_poses,
    split_job,
)
from .from_program import PlannedProgram, job_from_program, program_to_job, save_program
from .model import (
    MOVE_COMMANDS,
    POSITION_KINDS,
    POSTYPES,
    VARIABLE_KINDS,
    Call,
    Comment,
    Dout,
    Instruction,
    Job,
    JobFormat,
    Jump,
    Label,
    Move,
    Position,
    PosRef,
    Pulse,
    Speed,
    Timer,
    Verbatim,
    Wait,
    v_unit_comment,
    v_unit_of_comment,
)
from .parser import parse_instruction, parse_job
from .profiles import PROFILES, V_UNITS, ControllerProfile, WriteOptions, profile_for
from .pulses import PulseFit, fit_pulses, read_pulse_table
from .rules import RULES, RuleViolation, check_job
from .writer import format_fixed, instruction_text, save_job, write_job, write_program

__all__ = [
    "MOVE_COMMANDS",
    "POSITION_KINDS",
    "POSTYPES",
    "PROFILES",
    "PlannedProgram",
    "RULES",
    "VARIABLE_KINDS",
    "V_UNITS",
    "Call",
    "Comment",
    "ControllerProfile",
    "Dout",
    "Instruction",
    "IoEvent",
    "Job",
    "JobFormat",
    "Jump",
    "Label",
    "Move",
    "PosRef",
    "Position",
    "Pulse",
    "PulseFit",
    "RuleViolation",
    "Speed",
    "Timer",
    "Verbatim",
    "Wait",
    "WriteOptions",
    "check_job",
    "fit_pulses",
    "format_fixed",
    "instruction_text",
    "job_from_program",
    "program_to_job",
    "save_program",
    "joints_to_pulses",
    "parse_instruction",
    "parse_job",
    "part_name",
    "poses_to_rectan",
    "profile_for",
    "pulses_to_joints",
    "read_pulse_table",
    "rectan_to_poses",
    "save_job",
    "split_job",
    "v_unit_comment",
    "v_unit_of_comment",
    "write_job",
    "write_program",
]
