"""An rclpy message as plain JSON data, in the shape Foxglove's ROS 2 reader decodes it to
(field names of the .msg, lists for arrays, a single byte as a number), so that values
Foxglove decodes compare with ours by ``==`` (tests) and panels resolve paths (the drawing)."""

from __future__ import annotations

from typing import Any


def plain(value: Any) -> Any:
    if hasattr(value, "get_fields_and_field_types"):
        return {
            name: getattr(value, name)[0] if kind == "octet" else plain(getattr(value, name))
            for name, kind in value.get_fields_and_field_types().items()
        }  # a single byte field (rclpy: bytes of length 1) is a number to Foxglove
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if hasattr(value, "tolist"):  # numpy arrays (float64[] fields)
        return value.tolist()
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return [plain(v) for v in value]
    return value
