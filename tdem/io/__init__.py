"""The file formats tdem reads and writes, one owner each: the run folder (``run_folder``) and
LIGGGHTS' decks, dumps and meshes (``liggghts_export``, ``liggghts_dump``, ``liggghts_import``)."""
