"""The robot models' checks, now in :mod:`ftws.validation` (the bottom module every layer uses)."""

from ftws.validation import (  # noqa: F401
    as_count,
    as_length_scale,
    as_spatial_length_scale,
    as_vector,
    check_name,
    check_reach,
    check_task,
    describe_limits,
    is_concrete,
    joint_limits,
    limits_from_description,
)
