# expect: (file)
name: bad
ÿþ
