"""How executing a verified plan ended: each subtask's placement, the contacts, the outcome.

What the simulator did (:class:`ExecutionOutcome`, one :class:`SubtaskExecution` a
subtask) and what a whole scene of the online phase came to (:func:`classify`, one of
:data:`OUTCOMES`), in the words ``lfd run``, ``lfd evaluate`` and the station show.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["SubtaskExecution", "ExecutionOutcome", "OUTCOMES", "classify", "execution_line", "perceived_as_line",
           "PLACEMENT_TOLERANCE_MM", "PLACEMENT_TOLERANCE_DEG"]

# A part is at its goal when it lies this close to where the demos placed it relative to
# its place object (the placement accuracy we measure).
PLACEMENT_TOLERANCE_MM = 3.0
PLACEMENT_TOLERANCE_DEG = 2.0

# How one scene of the online phase can end (evaluation.json's ``outcome``).
OUTCOMES = {
    "success": "executed; every part at its goal and fastened; no unintended contact",
    "refused_perception": "the camera did not find every part",
    "refused_adaptation": "the learned paths could not be adapted (the reason says why)",
    "refused_verification": "verification refused the plan (or no joint trajectory was found)",
    "collided": "executed, but something touched what the plan did not intend",
    "misplaced": "executed without contact, but a part missed its goal or could not be fastened",
    "crashed": "the scene stopped with an error, or its process died, before it ended (the reason says which; "
               "lfd evaluate goes on with the others)",
}


@dataclass
class SubtaskExecution:
    """One executed subtask: where its part came to rest and what the human could do.
    ``part`` is the part as the plan names it (what perception took it for), ``body`` the
    simulator's body perceived as it (the same name unless identical parts were
    perceived the other way round)."""

    key: str
    part: str
    demonstrated_mm: float  # against the demonstrated placement on its place object
    demonstrated_deg: float
    goal_mm: float  # against the catalogue goal on the base part
    goal_deg: float
    fastened: bool
    message: str = ""
    pose: object = None  # RigidTransform: where the part lay in the world when measured
    body: str = ""  # the simulator's body perceived as the part ("": the part's own name)

    @property
    def at_goal(self) -> bool:
        return self.demonstrated_mm <= PLACEMENT_TOLERANCE_MM and self.demonstrated_deg <= PLACEMENT_TOLERANCE_DEG

    def to_dict(self) -> dict:
        return {"key": self.key, "part": self.part, "demonstrated_mm": self.demonstrated_mm,
                "demonstrated_deg": self.demonstrated_deg, "position_mm": self.goal_mm,
                "angle_deg": self.goal_deg, "fastened": self.fastened, "at_goal": self.at_goal,
                "message": self.message}


@dataclass(kw_only=True)
class ExecutionOutcome:
    """What the simulator did with a verified plan.

    Attributes
    ----------
    subtasks : list of SubtaskExecution
        In the order executed (fewer than planned when the collaborator stopped the robot).
    stopped_after : str or None
        The subtask after which the collaborator stopped the robot.
    halted_during : str or None
        The subtask during which a protective stop (Stop pressed) halted the cell.
    collisions : list of (time s, body, body)
        Contacts the plan did not intend (an arm touching anything, a cup touching a part
        it is not moving, anything touching an obstacle).
    disturbed : list of (subtask key, part, mm)
        Parts that moved although no subtask was moving them.
    perceived_as : dict of part -> body
        The parts perceived as another body than their own name's (identical parts seen
        the other way round): each was carried, fastened and measured as the part it was
        perceived as. Collisions and disturbed parts name the simulator's bodies.
    simulated_s, wall_s : float
    carried_on : list of str
        After a stop, what brought the cell back and went on (lines; empty: it ran
        straight through). See :meth:`after_stop`.
    """

    subtasks: list = field(default_factory=list)
    stopped_after: str | None = None
    halted_during: str | None = None
    collisions: list = field(default_factory=list)
    disturbed: list = field(default_factory=list)
    perceived_as: dict = field(default_factory=dict)
    simulated_s: float = 0.0
    wall_s: float = 0.0
    carried_on: list = field(default_factory=list)

    def after_stop(self, then: "ExecutionOutcome", *, way_back=None, words: str) -> "ExecutionOutcome":
        """This outcome (a run a stop cut short) and ``then``, the rest of its order
        executed on in the same cell, as one: the subtasks of both, every contact, and
        ``way_back`` (an lfd.stopped_cell.WayBackOutcome: the arm's way back to rest in
        between) with its contacts; ``words`` says what was done."""
        collisions = self.collisions + ([] if way_back is None else way_back.collisions) + then.collisions
        return ExecutionOutcome(perceived_as=dict(self.perceived_as), subtasks=self.subtasks + then.subtasks,
                                stopped_after=then.stopped_after,
                                halted_during=then.halted_during, collisions=collisions,
                                disturbed=self.disturbed + then.disturbed, simulated_s=then.simulated_s,
                                wall_s=self.wall_s + then.wall_s, carried_on=self.carried_on + [words] + then.carried_on)

    @property
    def complete(self) -> bool:
        return self.stopped_after is None and self.halted_during is None

    @property
    def success(self) -> bool:
        """Every subtask ran, every part is at its goal and fastened, nothing hit anything."""
        return (self.complete and not self.collisions and not self.disturbed
                and all(s.at_goal and s.fastened for s in self.subtasks))

    def to_dict(self) -> dict:
        return {"success": self.success, "complete": self.complete, "stopped_after": self.stopped_after,
                "halted_during": self.halted_during,
                "placement": {s.part: s.to_dict() for s in self.subtasks},
                "collisions": [{"time_s": t, "between": [a, b]} for t, a, b in self.collisions],
                "disturbed": [{"after": k, "part": p, "moved_mm": mm} for k, p, mm in self.disturbed],
                **({"perceived_as": [{"perceived_as": part, "body": body} for part, body in self.perceived_as.items()]}
                   if self.perceived_as else {}),
                "simulated_s": self.simulated_s, "wall_s": self.wall_s,
                **({"carried_on_after_stop": list(self.carried_on)} if self.carried_on else {})}


def classify(refusal=None, outcome: ExecutionOutcome | None = None) -> tuple:
    """(one of :data:`OUTCOMES`, the reason) of a scene that was refused
    (``refusal``, an lfd.online.Refusal) or executed (``outcome``)."""
    if refusal is not None:
        return f"refused_{refusal.stage}", refusal.reason
    assert outcome is not None, "classify takes a refusal or an outcome"
    if outcome.collisions or outcome.disturbed:
        if outcome.collisions:
            t, a, b = outcome.collisions[0]
            return "collided", f"contact {a} / {b} at {t:.2f} s"
        return "collided", f"{outcome.disturbed[0][1]} pushed {outcome.disturbed[0][2]:.1f} mm"
    if not outcome.success:
        missed = [s for s in outcome.subtasks if not (s.at_goal and s.fastened)]
        worst = max(outcome.subtasks, key=lambda s: s.demonstrated_mm)
        return "misplaced", "; ".join(f"{s.part} {s.demonstrated_mm:.1f} mm {s.demonstrated_deg:.1f} deg"
                                      + ("" if s.fastened else " not fastened") for s in (missed or [worst]))
    return "success", ""


def execution_line(done: SubtaskExecution) -> str:
    """One executed subtask: where its part lies against the demos and the catalogue goal."""
    return (f"{done.key}: {done.part} placed {done.demonstrated_mm:.2f} mm, {done.demonstrated_deg:.2f} deg from "
            f"where the demos placed it ({done.goal_mm:.2f} mm, {done.goal_deg:.2f} deg from the catalogue goal)"
            + ("; fastened" if done.fastened else f"; not fastened: {done.message}"))


def perceived_as_line(part: str, body: str) -> str:
    """A part perceived as another body than its own name's, in a collaborator's words."""
    return (f"the part perceived as {part} is the body {body}: identical parts, booked by where they were seen "
            f"({body} is carried to, fastened at and measured against {part}'s goal)")
