"""``python -m lagrangelab.lessons``: check (and optionally derive) the lesson files."""

from lagrangelab.lessons.loader import main

if __name__ == "__main__":
    raise SystemExit(main())
