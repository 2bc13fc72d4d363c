"""One run: the closed loop (``runner``), what it keeps (``record``, ``result``), its metrics, one scenario
over its plants (``experiment``) and a scenario made safe to run (``prepare``, ``memory``). May import
the composition root and everything below it; never outputs, sweep or the interfaces."""
