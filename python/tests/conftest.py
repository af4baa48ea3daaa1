"""Shared fixtures of the package's tests."""

import os
import signal
import threading
import time

import pytest


@pytest.fixture
def interrupt_after():
    """``interrupt_after(seconds, call)`` runs ``call`` with SIGINT sent to
    this process after ``seconds``, asserts that it raises
    KeyboardInterrupt and returns how long that took."""

    def run(seconds, call):
        # Python's own handler, whatever this process inherited: a shell that
        # starts a job in the background without job control makes it ignore
        # SIGINT, and Python then leaves SIGINT ignored.
        inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
            t0 = time.perf_counter()
            timer.start()
            with pytest.raises(KeyboardInterrupt):
                call()
            took = time.perf_counter() - t0
            timer.join()
        finally:
            signal.signal(signal.SIGINT, inherited)
        return took

    return run
