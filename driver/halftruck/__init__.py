"""Driver of the half-truck suspension FMU: runner, independent reference, validation, CLI."""

__version__ = "0.1.0"
