# Repoint comments that cite the shared specs (../shared/*.md, read outside the repository)
# at the in-repository notes under docs/. GNU sed, extended regexps:
#
#   sed -E -i -f scripts/repoint_spec_citations.sed $(git ls-files src README.md openapi/openapi.json)
#
# Idempotent: a path already under docs/ is preceded by '/', which the guards below exclude, so
# running it twice changes nothing. `bench/results/*.md`, `bench/README.md` and other repository
# Markdown files are not spec names and are left alone.

# Explicit relative paths to the shared folder.
s#\.\./shared/models/#docs/models/#g
s#\.\./shared/(formats|api)\.md#docs/\1.md#g

# models/<name>.md and models/README.md
s#(^|[^/[:alnum:]_.-])models/(README|lambert|phong|blinn_phong|cook_torrance|ward|ashikhmin_shirley|bagher_sgd|low_smooth|low_microfacet|guo_retro)\.md#\1docs/models/\2.md#g

# A bare model spec name: <name>.md
s#(^|[^/[:alnum:]_.-])(lambert|phong|blinn_phong|cook_torrance|ward|ashikhmin_shirley|bagher_sgd|low_smooth|low_microfacet|guo_retro)\.md#\1docs/models/\2.md#g

# formats.md and api.md
s#(^|[^/[:alnum:]_.-])(formats|api)\.md#\1docs/\2.md#g

# "docs/formats.md, section 3" / "docs/formats.md section 3" -> "docs/formats.md §3"
s#(docs/[[:alnum:]_/]+\.md`?),? section ([0-9]+)#\1 §\2#g
