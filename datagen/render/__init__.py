"""The only code that imports ``bpy``. Each module here runs inside a Blender-enabled
Python process (a render worker or a one-off subprocess), never inside the trainer."""
