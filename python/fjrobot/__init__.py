"""Python side of the flexible-joint robot FMU project.

Modules:
- robot:          robot description TOML loader (same schema the Rust crates parse)
- refdyn:         independent rigid-body dynamics reference built on Pinocchio
- transcriptions: direct transcriptions of SPEC §2-§4 (DAFC, MFPIC, trajectory), test oracles
- cosim:          closed-loop co-simulation master on fmpy's FMU2Slave

Only `robot` is imported eagerly; the others pull in heavier dependencies.
"""

from .robot import Joint, Link, Motor, Robot, load_robot, parse_robot

__all__ = ["Joint", "Link", "Motor", "Robot", "load_robot", "parse_robot"]
