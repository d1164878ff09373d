"""Python side of the flexible-joint robot FMU project.

Modules:
- robot:          robot description TOML loader (same schema the Rust crates parse)
- refdyn:         independent rigid-body dynamics reference built on Pinocchio
- transcriptions: direct transcriptions of SPEC §2-§4 (DAFC, MFPIC, trajectory), test oracles
- wiring:         what every coupling shares: model descriptions, the loop's connections, parameters
- cosim:          closed-loop co-simulation master on fmpy's FMU2Slave
- libcosim, ecos: the same loop in libcosim and in ecos (one step of delay)
- report:         the paper report (python -m fjrobot.report), the README's main command

Only `robot` is imported eagerly; the others pull in heavier dependencies.
"""

from .robot import Joint, Link, Motor, Robot, load_robot, parse_robot

__all__ = ["Joint", "Link", "Motor", "Robot", "load_robot", "parse_robot"]
