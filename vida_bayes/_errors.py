"""The one exception type that the command line turns into a clean error."""


class VidaInputError(ValueError):
    """Bad input from the user: a missing file, a malformed card, bad data.

    The command line prints ``vida <command>: error: <message>`` on one line
    and exits with status 2; nothing is written under ``--out``.  The message
    must say what is wrong and how to fix it.
    """
