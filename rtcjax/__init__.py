"""rtcjax: batched planning for reaching through clutter (MuJoCo native + MJX)."""

__version__ = "0.1.0"
