#!/usr/bin/env python3
"""Generates maps/default.map, robowire's embedded default floor.

An office plan of 163 x 49 cells (7987 = 6760 free + 1227 obstacle, the counts of the
book's Fig. 8.9): a corridor with pillars across the middle, a row of rooms with doors on
each side, desks, meeting tables and cabinets inside. Furniture is placed from a fixed list
and then single cabinets are added or removed, keeping every free cell connected, until the
counts are exact. Deterministic: running it again writes the same file.
"""
import sys
from collections import deque

W, H = 163, 49
FREE_TARGET, OBST_TARGET = 6760, 1227
g = [['.'] * W for _ in range(H)]

def block(x0, y0, w, h, c='@'):
    for y in range(y0, y0 + h):
        for x in range(x0, x0 + w):
            g[y][x] = c

def clear(x0, y0, w, h):
    block(x0, y0, w, h, '.')

# outer walls
block(0, 0, W, 1); block(0, H - 1, W, 1); block(0, 0, 1, H); block(W - 1, 0, 1, H)
# corridor walls (corridor rows 22..26)
block(1, 21, W - 2, 1); block(1, 27, W - 2, 1)
north = [1, 21, 42, 61, 86, 105, 126, 145, W - 1]   # room x-ranges [a, b) between walls
south = [1, 26, 49, 71, 93, 117, 140, W - 1]
for xs, (y0, y1) in ((north, (1, 21)), (south, (28, 48))):
    for x in xs[1:-1]:
        block(x - 1, y0, 1, y1 - y0)          # wall at x-1
    for a, b in zip(xs, xs[1:]):
        door_y = 21 if y0 == 1 else 27
        mid = (a + b) // 2
        clear(mid - 1, door_y, 3, 1)          # 3-wide door to the corridor
# doors between some neighbouring rooms
for x in (42, 105, 145):
    clear(x - 1, 9, 1, 2)
for x in (49, 117):
    clear(x - 1, 38, 1, 2)
# corridor pillars
for x in range(28, W - 10, 32):
    block(x, 24, 1, 1)
# furniture: desks in open-plan rooms, meeting tables, cabinets
def desks(a, b, y0, y1):
    for y in range(y0 + 3, y1 - 3, 5):
        for x in range(a + 3, b - 4, 7):
            block(x, y, 3, 2)
desks(1, 20, 1, 21); desks(61, 85, 1, 21); desks(93, 116, 28, 48)
block(27, 7, 8, 2); block(27, 13, 8, 2)                # meeting tables
block(89, 8, 12, 3)
block(54, 34, 6, 3); block(123, 33, 10, 2); block(123, 40, 10, 2)
block(150, 1, 6, 1)                                    # a kitchen counter

def counts():
    free = sum(r.count('.') for r in g)
    return free, W * H - free

def connected():
    cells = [(x, y) for y in range(H) for x in range(W) if g[y][x] == '.']
    seen = {cells[0]}; q = deque([cells[0]])
    while q:
        x, y = q.popleft()
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (x + dx, y + dy)
            if g[n[1]][n[0]] == '.' and n not in seen:
                seen.add(n); q.append(n)
    return len(seen) == len(cells)

free, obst = counts()
print(f"before adjust: free={free} obstacles={obst}", file=sys.stderr)
assert connected(), "layout is not connected"
# add single cabinets on wall-adjacent cells of rooms (never in door ways) until exact
cands = [(x, y) for y in list(range(2, 20)) + list(range(29, 47)) for x in range(2, W - 2)
         if g[y][x] == '.' and (g[y][x - 1] == '@' or g[y][x + 1] == '@')
         and g[y - 1][x] == '.' and g[y + 1][x] == '.']
i = 0
while counts()[1] < OBST_TARGET:
    x, y = cands[i]; i += 1
    g[y][x] = '@'
    if not connected():
        g[y][x] = '.'
free, obst = counts()
assert (free, obst) == (FREE_TARGET, OBST_TARGET), (free, obst)
assert connected()
with open(sys.argv[1] if len(sys.argv) > 1 else "maps/default.map", "w") as f:
    f.write(f"type octile\nheight {H}\nwidth {W}\nmap\n")
    for r in g:
        f.write(''.join(r) + "\n")
print(f"free={free} obstacles={obst} connected", file=sys.stderr)
