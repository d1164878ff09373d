"""Python side of the flexible-joint robot FMU project.

Modules:
- cli:            the `fjrobot` command (simulate, report, build)
- cosim:          closed-loop co-simulation master on fmpy's FMU2Slave, or FMU3Slave (fmi_version=3)
- fmi3io:         FMI 3.0 Float64 values by element name, arrays read and written whole
- libcosim, ecos: the same loop in libcosim and in ecos (one step of delay; FMI 2.0 only)
- ssp:            the loop's connections, read from the SSP that build-fmu writes
- wiring:         what every coupling shares: model descriptions (FMI 3.0 arrays as element
                  names), parameters, step checks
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
