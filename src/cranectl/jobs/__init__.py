"""The jobs the command line runs that belong to no larger part: one simulation
(:mod:`cranectl.jobs.simulate`) and one real-time run against a rig
(:mod:`cranectl.jobs.run`). Each takes what the command line has parsed and checked
(the crane, the controller, the reference, the output folder), does the work, writes
its files and says what it did; a problem found on the way is a :class:`JobError`, one
line naming the bad value."""


class JobError(ValueError):
    """A job cannot go on for something the user asked for (an output folder it cannot
    write, a rig it refuses); the message is one line naming it."""


__all__ = ["JobError"]
