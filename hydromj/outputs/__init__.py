"""Layer: outputs. What a user looks at: figures, reports, videos and Rerun recordings of saved runs.

- :mod:`.style`: one colour and order per controller, everywhere;
- :mod:`.figures`, :mod:`.report`: the paper-like figures and report.md;
- :mod:`.render`, :mod:`.overlay`, :mod:`.video`: off-screen frames, their text overlay, the mp4;
- :mod:`.recording`: the Rerun recording.

May import every layer below it (foundations, physics, controllers, scenarios, sim, analysis);
never studies, envs or command lines.
"""
