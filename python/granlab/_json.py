"""JSON text that must hold one object (a config file, a stored row)."""
import json


def json_object(text, what: str, error=ValueError) -> dict:
    """``text`` parsed; ``error`` naming ``what`` when it is not JSON or not an object."""
    try:
        obj = json.loads(text)
    except ValueError as e:
        raise error(f"{what} is not valid JSON: {e}") from None
    if not isinstance(obj, dict):
        raise error(f"{what} must hold a JSON object")
    return obj
