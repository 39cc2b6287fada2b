def mjcf_text(*a, **k): raise NotImplementedError
