"""The command line's messages: exotask's INFO lines printed once each, even when another library has put a
handler on the root logger (LiteRT's converter does), and the logging state as it was afterwards."""

from __future__ import annotations

import logging

from exotask.cli.app import console_messages


def test_a_message_is_printed_once_beside_a_root_handler(capsys):
    root = logging.getLogger()
    seen: list[str] = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            seen.append(record.getMessage())

    extra = Collect(level=logging.INFO)
    root.addHandler(extra)
    logger = logging.getLogger("exotask")
    before = (logger.level, logger.propagate, list(logger.handlers))
    try:
        with console_messages():
            logging.getLogger("exotask.deploy.litert").info("TFLM on 10 test windows")
        assert capsys.readouterr().out.count("TFLM on 10 test windows") == 1
        assert seen == []  # the root handler did not print it again
        assert (logger.level, logger.propagate, list(logger.handlers)) == before
        logging.getLogger("exotask.deploy").warning("outside the block")
        assert seen == ["outside the block"]  # outside it, a program's own logging setup gets exotask's records
    finally:
        root.removeHandler(extra)
