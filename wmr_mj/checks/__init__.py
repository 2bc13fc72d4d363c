"""The field checks every section uses: the typed schema reader (``schema``: ``check_fields``, ``build``)
and the documented ranges of every number (``limits``). The bottom layer: imports nothing of wmr_mj or controllers."""
