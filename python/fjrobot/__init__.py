"""Python side of the flexible-joint robot FMU project.

Modules:
- cli:            the `fjrobot` command (simulate, report, build)
- cosim:          closed-loop co-simulation master on fmpy's FMU2Slave
- libcosim, ecos: the same loop in libcosim and in ecos (one step of delay)
- ssp:            the loop's connections, read from the SSP that build-fmu writes
- wiring:         what every coupling shares: model descriptions, parameters, step checks
- simulate:       `fjrobot simulate`
- report:         the paper report (`fjrobot report`), a package
- robot:          robot description TOML loader (same schema the Rust crates parse)
- progress, paths: progress lines; where the checkout and the FMUs are

Nothing is imported eagerly: `import fjrobot` stays cheap, so the command's --help answers at once.
"""

_ROBOT = ("Joint", "Link", "Motor", "Robot", "load_robot", "parse_robot")
__all__ = list(_ROBOT)


def __getattr__(name: str):
    if name in _ROBOT:
        from . import robot

        return getattr(robot, name)
    raise AttributeError(f"module 'fjrobot' has no attribute {name!r}")
