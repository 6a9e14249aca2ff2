"""How an operator reports an outcome: one short sentence first, the whole message in the Info log.

Blender's status bar shows one line of the last report, cut where it runs out of room (a long
warning came out as a bare warning sign and an empty banner). So the status bar gets the headline,
what happened in a few words; the whole message goes to the Info log, reported just before it,
and stays in the panel (cam.tltc.last_message, wrapped). Pure: no bpy."""

from __future__ import annotations

HEADLINE_CHARS = 90
MORE = " (details in the Info log and the panel)"


def headline(message: str, limit: int = HEADLINE_CHARS) -> str:
    """The message's first clause (up to its first '; ' or '. '), and where that is still longer
    than `limit`, up to its first ': ', else cut at a word before `limit` with an ellipsis."""
    text = message.strip()
    cuts = [i for i in (text.find("; "), text.find(". ")) if i > 0]
    first = text[: min(cuts)] if cuts else text
    if len(first) > limit:
        colon = first.find(": ")
        if 0 < colon <= limit:
            first = first[:colon]
        else:
            cut = first.rfind(" ", 0, limit)
            first = first[: cut if cut > 0 else limit] + "…"
    return first.rstrip(".,:;")


SHORT_CHARS = 120  # a message this long fits the status bar as it is


def report(op, level: str, message: str) -> None:
    """op.report the outcome: a long INFO or WARNING goes whole to the Info log (INFO), then its
    headline at `level` (what the status bar shows). An ERROR is reported whole (it says what to
    fix, and a headless caller reads it from the exception), as is a message that is short already."""
    short = headline(message)
    if level == "ERROR" or len(message) <= SHORT_CHARS or short == message.strip().rstrip("."):
        op.report({level}, message)
        return
    op.report({"INFO"}, message)
    op.report({level}, short + MORE)
