"""Registers the sweep tests' controllers (sweep_plugin.py) in every Python process started
with this folder on PYTHONPATH, lazily: only an entry point, resolved on first use."""

try:
    from robosim import control

    for _name, _attr in (("sleepy", "Sleepy"), ("explode", "Explode")):
        if _name not in control.CONTROLLERS:
            control.register(_name, f"sweep_plugin:{_attr}")
except Exception:  # noqa: BLE001 - never break an interpreter's start
    pass
