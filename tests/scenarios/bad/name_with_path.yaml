# expect: name
name: ../../escape
