"""What the page says once the robot stopped before the end: which subtask halted, what
the cups hold, where the arms are, what was done and what the station can do next."""

from __future__ import annotations

__all__ = ["stop_summary"]


def stop_summary(*, reason: str, outcome, halt, order: list, actions: list) -> dict:
    """The page's account of a run that did not finish.

    Parameters
    ----------
    reason : str
        Why it stopped ("Stop pressed", "the driving browser went away", ...).
    outcome : lfd.outcomes.ExecutionOutcome
        What the simulator did (``halted_during`` or ``stopped_after``).
    halt : lfd.station.live.Halt or None
        Where a protective stop left the cell; None when the robot stopped between
        subtasks (both arms at rest, nothing held).
    order : list of str
        The planned order's subtask keys.
    actions : list of dict
        What the station offers now: {command, label} each (the way back to rest, the
        rest planned from here, the run ended).

    Returns
    -------
    dict
        ``headline`` (one line), ``subtask`` and ``action`` (where it stopped), ``held``
        ({arm, part} for each cup that holds a part), ``arms`` (a line per arm), ``done``
        and ``not_done`` (subtask keys), ``next_steps`` (lines), ``actions``.
    """
    done = [s.key for s in outcome.subtasks]
    not_done = [key for key in order if key not in done]
    held = [] if halt is None else [{"arm": arm, "part": part} for arm, part in sorted(halt.held.items()) if part]
    if halt is not None:
        action = halt.segment.action if halt.segment is not None else None
        where = f"during {halt.subtask}" + (f" ({action})" if action else "")
        holds = "; ".join(f"the {h['arm']} arm's cup holds {h['part']}" for h in held) or "no cup holds a part"
        headline = f"{reason} {where}: {holds}"
        moving = halt.segment.arm if halt.segment is not None else None
        arms = []
        for arm, cup in sorted(halt.cups.items()):
            at = f"its cup at ({cup.x_m:.2f}, {cup.y_m:.2f}, {cup.z_m:.2f}) m"
            arms.append(f"the {arm} arm stopped where it was, {at}" if arm == moving else
                        f"the {arm} arm at rest, {at}")
        subtask = halt.subtask
    else:
        after = outcome.stopped_after or (done[-1] if done else None)
        where = f"after {after}" if after else "before the first subtask"
        headline = f"{reason} {where}: both arms at rest, no cup holds a part"
        action, arms, subtask = None, ["both arms at rest"], None
    fastened = [s.part for s in outcome.subtasks if s.fastened]
    next_steps = []
    if halt is not None:
        next_steps.append("Bring the arm back: it retraces the verified motion it was making (a part on its cup is "
                          "put back where it was taken, one just placed stays and is fastened), then rests.")
    if not_done:
        next_steps.append("Plan the rest from here, once both arms rest: " + ", ".join(not_done) + " planned and "
                          "verified again in the cell as it is, then executed with your go-ahead.")
    next_steps.append("End the run: recorded as interrupted" + (f" after {', '.join(done)}" if done else ", nothing done")
                      + (f" ({', '.join(fastened)} fastened to the base)" if fastened else "") + "; it is not rated.")
    next_steps.append("New run: the run is ended so, and the camera looks at the scene afresh; this simulated cell "
                      "sets the parts out again as the scenario has them.")
    if held:
        next_steps.insert(0, "On a real cell the part hangs on the cup: keep clear of " + " and ".join(
            h["part"] for h in held) + " until the arm has put it back.")
    return {"headline": headline, "subtask": subtask, "action": action, "held": held, "arms": arms,
            "done": done, "not_done": not_done, "next_steps": next_steps, "actions": list(actions)}
