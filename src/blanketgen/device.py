"""The error every backend (cloth or renderer) raises for a device it cannot find: below
the registries and the engines, so each backend package can raise it on its own."""


class DeviceError(ValueError):
    """A device (``--device cuda:1``) that the backend cannot find."""
