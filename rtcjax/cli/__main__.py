"""`python -m rtcjax.cli`: the `rtc` command."""

from . import main

main()
