#!/usr/bin/env python3
"""Renders a terminal capture with ANSI colours (`tmux capture-pane -e -p`) into a PNG,
cell by cell in DejaVu Sans Mono: the README's screenshot of `smiarc top`.

    python3 scripts/ansi-to-png.py capture.txt out.png   (needs Pillow)
"""

import re
import sys
import unicodedata

from PIL import Image, ImageDraw, ImageFont

FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf"
BG = (24, 26, 33)
FG = (220, 220, 220)
BASIC = [(40, 42, 54), (230, 80, 80), (90, 200, 110), (230, 200, 90), (90, 140, 230), (200, 110, 220), (90, 200, 210), (220, 220, 220)]
BRIGHT = [(110, 112, 124), (255, 120, 120), (130, 240, 150), (255, 235, 130), (130, 180, 255), (240, 150, 255), (130, 240, 250), (255, 255, 255)]
SGR = re.compile(r"\x1b\[([0-9;]*)m")


def xterm256(n: int):
    if n < 8:
        return BASIC[n]
    if n < 16:
        return BRIGHT[n - 8]
    if n < 232:
        n -= 16
        return tuple(0 if c == 0 else 55 + 40 * c for c in (n // 36, (n // 6) % 6, n % 6))
    g = 8 + 10 * (n - 232)
    return (g, g, g)


def apply(codes, fg, bold):
    it = iter(codes or [0])
    for c in it:
        if c == 0:
            fg, bold = FG, False
        elif c == 1:
            bold = True
        elif c == 22:
            bold = False
        elif 30 <= c <= 37:
            fg = BASIC[c - 30]
        elif 90 <= c <= 97:
            fg = BRIGHT[c - 90]
        elif c == 39:
            fg = FG
        elif c == 38:
            kind = next(it, None)
            if kind == 5:
                fg = xterm256(next(it, 7))
            elif kind == 2:
                fg = (next(it, 0), next(it, 0), next(it, 0))
    return fg, bold


def add(out, text, fg, bold):
    for ch in text:
        if unicodedata.combining(ch) and out:
            c, f, b = out[-1]
            out[-1] = (c + ch, f, b)  # a combining mark shares its base's cell (θ̂, ρ̂)
        else:
            out.append((ch, fg, bold))


def cells(line):
    fg, bold, out, pos = FG, False, [], 0
    for m in SGR.finditer(line):
        add(out, line[pos:m.start()], fg, bold)
        fg, bold = apply([int(x) for x in m.group(1).split(";") if x], fg, bold)
        pos = m.end()
    add(out, line[pos:], fg, bold)
    return out


def main():
    src, dst = sys.argv[1], sys.argv[2]
    lines = [cells(l.rstrip("\n")) for l in open(src, encoding="utf-8")]
    font = ImageFont.truetype(FONT, 15)
    bold_font = ImageFont.truetype(FONT.replace(".ttf", "-Bold.ttf"), 15)
    w, h = int(font.getlength("M")), 19
    cols = max(len(l) for l in lines)
    img = Image.new("RGB", (cols * w + 20, len(lines) * h + 20), BG)
    d = ImageDraw.Draw(img)
    for y, line in enumerate(lines):
        for x, (ch, fg, bold) in enumerate(line):
            if ch != " ":
                d.text((10 + x * w, 10 + y * h), ch, fill=fg, font=bold_font if bold else font)
    img.save(dst)


if __name__ == "__main__":
    main()
