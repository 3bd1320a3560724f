"""The tree of a URDF: one root link, one parent joint per link, no kinematic loop.

urdfdom builds the link tree from the joints' ``<parent>``/``<child>`` links.  A loop (a closed
chain, or a joint whose parent is its child) makes Pinocchio's parser recurse until it crashes
(a segmentation fault); a link that is the child of two joints silently loses one of them (the
robot has a joint less); two links without a parent joint (two roots) are refused with a message
on stderr only.  :func:`check_tree` refuses the three with one line naming the file and the
joints or links.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from iwr_calib.errors import InputError


def _names(items) -> str:
    return ", ".join(items)


def find_loop(joints: Sequence[tuple[str, str, str]]) -> list[str] | None:
    """The joints ``(name, parent link, child link)`` of one directed loop parent -> child, in
    order, or None.  Iterative depth-first search (a URDF may have thousands of links)."""
    out: dict[str, list[tuple[str, str]]] = {}
    for name, parent, child in joints:
        out.setdefault(parent, []).append((name, child))
    state: dict[str, int] = {}                 # 1: on the current path, 2: done
    for start in out:
        if state.get(start):
            continue
        path: list[tuple[str, str]] = []       # (joint into the link, link) from start
        stack = [(start, iter(out.get(start, ())))]
        state[start] = 1
        links_on_path = [start]
        while stack:
            link, it = stack[-1]
            step = next(it, None)
            if step is None:
                stack.pop()
                state[link] = 2
                links_on_path.pop()
                if path:
                    path.pop()
                continue
            joint, child = step
            if state.get(child) == 1:           # back to a link of the current path: a loop
                k = links_on_path.index(child)
                return [j for j, _ in path[k:]] + [joint]
            if state.get(child) == 2:
                continue
            state[child] = 1
            path.append((joint, child))
            links_on_path.append(child)
            stack.append((child, iter(out.get(child, ()))))
    return None


def check_tree(path: str | Path, links: Sequence[str], joints: Sequence[tuple[str, str, str]]) -> None:
    """:class:`InputError` for a kinematic loop, a link with two parent joints or two root links.

    ``links``: the link names; ``joints``: ``(name, parent link, child link)`` per joint (names
    checked to exist by :func:`iwr_calib.serial.urdf_check.check_urdf`)."""
    loop = find_loop(joints)
    if loop is not None:
        raise InputError(f"{path}: the joints {_names(loop)} form a kinematic loop (each one's child link is the next "
                         "one's parent); a URDF describes a tree: remove one of them (a closed chain cannot be "
                         "read)")
    parents: dict[str, list[str]] = {}
    for name, _parent, child in joints:
        parents.setdefault(child, []).append(name)
    for link in links:
        if len(parents.get(link, ())) > 1:
            raise InputError(f"{path}: link {link!r} has two parent joints ({_names(parents[link])}); a URDF link has "
                             "one parent joint (Pinocchio would drop the others)")
    roots = [link for link in links if link not in parents]
    if len(roots) > 1:
        more = f" and {len(roots) - 2} more" if len(roots) > 2 else ""
        raise InputError(f"{path}: {len(roots)} root links (links that are no joint's child): {roots[0]!r} and "
                         f"{roots[1]!r}{more}; a URDF has one root: attach the others with a joint")
