"""The recovery check both fit tests share: each excited parameter near the truth, in value and in deviations."""


def assert_recovered(parameters, result, truth, tolerance, z_limit, current_tolerance):
    """Every excited parameter within `tolerance` (a fraction) of the truth and within `z_limit` of its own
    standard deviations; the current, excited or not, within `current_tolerance` [m/s]."""
    for parameter, value, std, true, excited in zip(parameters, result.values, result.std, truth, result.is_excited,
                                                    strict=True):
        if parameter.group == "current":
            assert abs(value - true) < current_tolerance, parameter.label  # [m/s]
        elif excited:
            assert abs(value - true) <= tolerance * true, (parameter.label, value, true)
            assert abs(value - true) <= z_limit * std, (parameter.label, value, true, std)
