"""Words in the messages fk prints."""


def count(n: int, noun: str, plural: str | None = None) -> str:
    """'1 frame', '4 frames', '2 vertices' (``plural`` when adding s is wrong)."""
    return f"{n:,} {noun if n == 1 else plural or noun + 's'}"
