"""A rendered frame's truth as the workbench's message types (what ``/truth/*`` topics carry)."""

from __future__ import annotations

from plugins.dataset.render import RenderedFrame
from plugins.messages import (
    JOINTS,
    Action,
    Frame,
    Joint2D,
    Joint3D,
    Person2D,
    Person3D,
    PersonAction,
    Pose2D,
    Pose3D,
    ViewLabel,
)
from workbench import Message

TRUTH_TOPICS: dict[str, str] = {
    "pose2d": "/truth/pose2d",
    "pose3d": "/truth/pose3d",
    "action": "/truth/action",
    "view": "/truth/view",
    "camera": "/truth/camera",
}
"""Output port → the topic ``workbench dataset render`` records it on."""


def truth_messages(rendered: RenderedFrame) -> dict[str, Message]:
    """The frame's image and truth, by the source node's output ports.

    Every joint of every person is present (the truth knows where hidden joints are); ``visible``
    says whether the image shows it.
    """
    frame = rendered.index
    people_2d = [
        Person2D(
            id=pid,
            joints={
                name: Joint2D(
                    x=float(rendered.joints_2d[i, k, 0]),
                    y=float(rendered.joints_2d[i, k, 1]),
                    visible=bool(rendered.visible[i, k]),
                )
                for k, name in enumerate(JOINTS)
            },
        )
        for i, pid in enumerate(rendered.ids)
    ]
    people_3d = [
        Person3D(
            id=pid,
            joints={
                name: Joint3D(
                    x=float(rendered.joints_3d[i, k, 0]),
                    y=float(rendered.joints_3d[i, k, 1]),
                    z=float(rendered.joints_3d[i, k, 2]),
                    visible=bool(rendered.visible[i, k]),
                )
                for k, name in enumerate(JOINTS)
            },
        )
        for i, pid in enumerate(rendered.ids)
    ]
    camera = rendered.camera.model_copy(update={"frame": frame})
    return {
        "image": Frame(frame=frame, image=rendered.image),
        "pose2d": Pose2D(frame=frame, people=people_2d),
        "pose3d": Pose3D(frame=frame, frame_id="camera", people=people_3d),
        "camera": camera,
        "view": ViewLabel(frame=frame, view=rendered.view, azimuth_deg=rendered.azimuth_deg),
        "action": Action(
            frame=frame,
            people=[
                PersonAction(id=pid, label=label)
                for pid, label in zip(rendered.ids, rendered.actions, strict=True)
            ],
        ),
    }
