"""Words a person reads on a figure or a report, for the identifiers the runtime uses.

``joint_title``: a joint's config name as a title ("elbow_flexion" → "Elbow flexion"); the config's joint
names are the vocabulary of the robot config (configs/robot), so any robot gets readable titles without a
table. ``STATE_WORDS``: the supervisor's run states as a clinician says them ("ESTOP" → "emergency stop").
Display only: nothing here is parsed back.
"""

from __future__ import annotations

#: the run states of ``safety.state.RunState`` as plain words
STATE_WORDS = {
    "IDLE": "idle", "ARMING": "arming", "HOLD": "holding the arm", "RUNNING": "running", "PAUSED": "paused",
    "STOPPING": "stopping", "SAFE_OFF": "stopped, motors off", "ESTOP": "emergency stop", "FAULT": "fault",
}


def joint_title(name: str) -> str:
    """``"elbow_flexion"`` → ``"Elbow flexion"``."""
    words = name.replace("_", " ").strip()
    return words[:1].upper() + words[1:]


def state_words(state: str) -> str:
    """A run state in plain words (an unknown state as it is)."""
    return STATE_WORDS.get(state, state.lower().replace("_", " "))
