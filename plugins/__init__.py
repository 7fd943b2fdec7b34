"""Built-in corrkit plugins. Each submodule's ``MANIFEST`` is light; implementations load lazily."""
