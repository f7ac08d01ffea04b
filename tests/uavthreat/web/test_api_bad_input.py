"""Bad input of the JSON API that used to get an answer for something else: paths that are not
the mission's flight, misspelt keys that left the defaults in force, a replay of a map whose
target is cut off, and the raw OS text of a failed save. Each gets a 400 naming the field."""

from __future__ import annotations

import pytest

from .helpers import assert_refused, mission_of

# tiny: origin (0, 0) = cell 0, target (0, 6) = cell 6; the direct route is cells 0..6
DIRECT = [0, 1, 2, 3, 4, 5, 6]


# ------------------------------------------------------------------------------ evaluate
@pytest.mark.parametrize(
    ("paths", "words"),
    [
        ([[0, 1, 2]], "paths[0] runs from cell 0 to 2"),
        ([[1, 2, 3, 4, 5, 6]], "paths[0] runs from cell 1 to 6"),
        ([DIRECT, [0, 1, 2]], "paths[1] runs from cell 0 to 2"),
        ([DIRECT + [5, 6]], "paths[0] enters the target 6 before its last cell"),
    ],
)
@pytest.mark.parametrize("with_mc", [False, True])
def test_evaluate__a_path_that_is_not_the_missions_flight_is_refused(client, paths, words, with_mc):
    body = {"mission": mission_of("tiny"), "paths": paths}
    if with_mc:
        body["monte_carlo"] = {"episodes": 100, "seed": 0}
    res = client.post("/api/evaluate", json=body)
    assert_refused(res, 400, words)
    if "runs from" in words:
        assert "origin 0" in res.json()["error"] and "target 6" in res.json()["error"]


def test_evaluate__the_missions_own_paths_still_get_numbers(client):
    res = client.post("/api/evaluate", json={"mission": mission_of("tiny"), "paths": [DIRECT]})
    assert res.status_code == 200, res.text
