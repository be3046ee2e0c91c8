"""Write the grid scenario of a large fleet (``coord_ros.swarms.grid``) as YAML: ``N``
vehicles on a square grid 1 m apart turning about its centre, separation 0.3 m between
every pair (``N (N - 1) / 2`` rows), 20 s at dt 0.05 s.

    python bench/grid.py 1000 > grid1000.yaml; coord check grid1000.yaml
    python bench/grid.py 1000 --mix mixed --duration 5 --out grid.yaml
"""
import argparse
from pathlib import Path
import sys

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from coord_ros.swarms import grid, MIXES  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('n', type=int, help='number of vehicles')
    ap.add_argument('--mix', default='unicycle', choices=sorted(MIXES))
    ap.add_argument('--duration', type=float, default=20.0, help='seconds (default 20)')
    ap.add_argument('--dt', type=float, default=0.05, help='step [s] (default 0.05)')
    ap.add_argument('--out', help='file to write (default: standard output)')
    args = ap.parse_args(argv)
    text = yaml.safe_dump(grid(args.n, args.mix, duration=args.duration, dt=args.dt),
                          sort_keys=False)
    if args.out:
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)


if __name__ == '__main__':
    main()
