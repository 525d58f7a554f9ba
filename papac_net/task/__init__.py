"""The joint pick-and-place task: layout, protocol, state machine and trial records."""

from papac_net.task.layout import Layout, Protocol, SideLayout, TaskConfig, load_task_config
from papac_net.task.record import TrialRecord
from papac_net.task.table import Event, Task

__all__ = ["Event", "Layout", "Protocol", "SideLayout", "Task", "TaskConfig", "TrialRecord", "load_task_config"]
