"""The body fixes on a generated motion: the rigid skeleton fit, the push out of the object, the
planted feet held."""
