"""Layouts of the flat float64 arrays the compiled loops carry, each declared once.

A layout is an ordered list of named blocks with their sizes, as PX4's generated ``state.h`` and the Crazyflie's
``KC_STATE_*`` declare a filter's state. Offsets, slices and the total size are derived from it, so a block is never
written twice (once as a slice, once as an int) and never read by number::

    STATE = Layout("state", position=3, velocity=3)
    STATE.position.start  # 0: an int, a compile-time constant inside numba
    STATE.velocity.slice  # slice(3, 6)
    STATE.size  # 6

The module that reads an array owns its layout and exports the derived constants with named prefixes
(``STATE_POSITION``, ``POSITION``, ``STATE_SIZE``); numba freezes such module-level ints and slices at compile time.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Block:
    """One named block of a layout: ``size`` entries from ``start``."""

    name: str
    start: int
    size: int

    @property
    def stop(self) -> int:
        return self.start + self.size

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)

    def at(self, index: int) -> int:
        """The offset of entry ``index`` of the block (0-based); IndexError outside it."""
        if not 0 <= index < self.size:
            raise IndexError(f"{self.name} has {self.size} entries, not an entry {index}")
        return self.start + index


class Layout:
    """Named blocks in order, each of a size ≥ 1; attribute access by block name gives its :class:`Block`."""

    def __init__(self, name: str, **sizes: int) -> None:
        self.name = name
        blocks: dict[str, Block] = {}
        start = 0
        for block, size in sizes.items():
            if not isinstance(size, int) or size < 1:
                raise ValueError(f"layout {name}: block {block} needs a size ≥ 1, not {size!r}")
            blocks[block] = Block(block, start, size)
            start += size
        self._blocks = blocks
        self.size = start

    def __getattr__(self, block: str) -> Block:
        try:
            return self.__dict__["_blocks"][block]
        except KeyError:
            raise AttributeError(f"layout {self.__dict__.get('name', '?')} has no block {block!r}") from None

    @property
    def blocks(self) -> tuple[Block, ...]:
        return tuple(self._blocks.values())

    def names(self) -> tuple[str, ...]:
        """One name per entry: the block's name, with the entry's index for blocks longer than one."""
        return tuple(b.name if b.size == 1 else f"{b.name}[{i}]" for b in self._blocks.values() for i in range(b.size))

    def __repr__(self) -> str:
        inner = ", ".join(f"{b.name}={b.size}" for b in self._blocks.values())
        return f"Layout({self.name!r}, {inner})"
