"""Every impossible high-level action is refused with a message that names the problem."""

import math

import pytest

from rtcjax.human import ActionError, HighLevelAction, validate_action
from rtcjax.scene.random import random_scene

SCENE = random_scene("ch4", 0)
BLOCKER = SCENE.names[1]


@pytest.mark.parametrize(
    "action, message",
    [
        (HighLevelAction("nosuch", 0.4, 0.0), "unknown object 'nosuch'"),
        (HighLevelAction("wall_left", 0.4, 0.0), "'wall_left' is a static obstacle"),
        (HighLevelAction("wall_back", 0.4, 0.0), "'wall_back' is a static obstacle"),
        (HighLevelAction(BLOCKER, 0.80, 0.0), "outside the shelf interior"),
        (HighLevelAction(BLOCKER, 0.40, -0.60), "outside the shelf interior"),
        (HighLevelAction(BLOCKER, 0.10, 0.0), "outside the shelf interior"),
        (HighLevelAction(BLOCKER, 0.60, 0.0), "inside wall_back"),
        (HighLevelAction(BLOCKER, 0.40, 0.409), "inside wall_left"),
        (HighLevelAction(BLOCKER, 0.40, 0.39), f"'{BLOCKER}' does not fit"),
        (HighLevelAction(BLOCKER, 0.21, 0.0), "stick out of the shelf front"),
        (HighLevelAction(BLOCKER, math.nan, 0.0), "not a finite point"),
    ],
)
def test_invalid_actions_are_rejected_with_their_message(action, message):
    with pytest.raises(ActionError) as e:
        validate_action(SCENE, action)
    assert message in str(e.value)


def test_valid_push_and_reach_now_pass():
    a = HighLevelAction(BLOCKER, 0.40, 0.20)
    assert validate_action(SCENE, a) is a
    reach = HighLevelAction(SCENE.goal, 99.0, 99.0)      # the goal = reach now; the point is ignored
    assert validate_action(SCENE, reach).is_reach(SCENE)
