# a document with nothing but this comment
